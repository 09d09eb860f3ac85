// The data of VTK XML DataArrays (read by plugins/read_vtk_xml.cpp): the numeric types, base64, the block
// compressors (zlib, LZ4, LZMA) and the size headers that precede binary and appended data. Everything here
// throws std::runtime_error with what is wrong; the reader adds the file and the array.
//
// Binary data (inline base64 or appended) is a header of UInt32 or UInt64 words (header_type), then data:
// - uncompressed: one word, the data's byte count, then the bytes (base64: header and data encoded
//   together);
// - compressed: words [blocks, block size, size of the last block (0 = a full one), compressed size of each
//   block], then the compressed blocks one after another (base64: the header encoded on its own, then the
//   blocks together). Each block holds `block size` bytes before compression.
#pragma once
#include <lz4.h>
#include <lzma.h>
#include <zlib.h>

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace egk_vtk_xml {

using Bytes = std::vector<unsigned char>;

[[noreturn]] inline void fail(const std::string& what) {
  throw std::runtime_error(what);
}

// a * b, refused if it overflows size_t.
inline std::size_t checked_product(std::size_t a, std::size_t b, const char* what) {
  if (a != 0 && b > std::numeric_limits<std::size_t>::max() / a)
    fail(std::string(what) + " overflows: " + std::to_string(a) + " x " + std::to_string(b));
  return a * b;
}

inline std::size_t checked_sum(std::size_t a, std::size_t b, const char* what) {
  if (b > std::numeric_limits<std::size_t>::max() - a)
    fail(std::string(what) + " overflows: " + std::to_string(a) + " + " + std::to_string(b));
  return a + b;
}

// ---- numeric types ---------------------------------------------------------------------------------------

enum class Scalar { kInt8, kUInt8, kInt16, kUInt16, kInt32, kUInt32, kInt64, kUInt64, kFloat32, kFloat64 };

// The type of a DataArray's `type` attribute; false for a type this reader does not take (String, Bit).
inline bool scalar_of(const std::string& name, Scalar& scalar) {
  static const struct {
    const char* name;
    Scalar scalar;
  } kNames[] = {{"Int8", Scalar::kInt8},      {"UInt8", Scalar::kUInt8},   {"Int16", Scalar::kInt16},
                {"UInt16", Scalar::kUInt16},  {"Int32", Scalar::kInt32},   {"UInt32", Scalar::kUInt32},
                {"Int64", Scalar::kInt64},    {"UInt64", Scalar::kUInt64}, {"Float32", Scalar::kFloat32},
                {"Float64", Scalar::kFloat64}};
  for (const auto& entry : kNames)
    if (name == entry.name) return scalar = entry.scalar, true;
  return false;
}

inline std::size_t scalar_size(Scalar scalar) {
  switch (scalar) {
    case Scalar::kInt8:
    case Scalar::kUInt8:
      return 1;
    case Scalar::kInt16:
    case Scalar::kUInt16:
      return 2;
    case Scalar::kInt32:
    case Scalar::kUInt32:
    case Scalar::kFloat32:
      return 4;
    default:
      return 8;
  }
}

inline bool scalar_is_float(Scalar scalar) {
  return scalar == Scalar::kFloat32 || scalar == Scalar::kFloat64;
}

inline bool scalar_is_signed(Scalar scalar) {
  return scalar == Scalar::kInt8 || scalar == Scalar::kInt16 || scalar == Scalar::kInt32 ||
         scalar == Scalar::kInt64;
}

// The unsigned word of `size` bytes at p in the file's byte order.
inline std::uint64_t load_word(const unsigned char* p, std::size_t size, bool big_endian) {
  std::uint64_t word = 0;
  for (std::size_t k = 0; k < size; ++k) word = word << 8 | p[big_endian ? k : size - 1 - k];
  return word;
}

// One value of the type at p as a double (64-bit integers beyond 2^53 rounded).
inline double load_double(const unsigned char* p, Scalar scalar, bool big_endian) {
  const std::size_t size = scalar_size(scalar);
  const std::uint64_t word = load_word(p, size, big_endian);
  if (scalar == Scalar::kFloat32) {
    const std::uint32_t bits = std::uint32_t(word);
    float f;
    std::memcpy(&f, &bits, sizeof f);
    return f;
  }
  if (scalar == Scalar::kFloat64) {
    double d;
    std::memcpy(&d, &word, sizeof d);
    return d;
  }
  if (!scalar_is_signed(scalar)) return double(word);
  const unsigned shift = unsigned(64 - 8 * size);  // sign-extend
  return double(std::int64_t(word << shift) >> shift);
}

// One integer value at p (an index or a cell type): false for a float type or a UInt64 beyond int64.
inline bool load_integer(const unsigned char* p, Scalar scalar, bool big_endian, std::int64_t& value) {
  if (scalar_is_float(scalar)) return false;
  const std::size_t size = scalar_size(scalar);
  const std::uint64_t word = load_word(p, size, big_endian);
  if (!scalar_is_signed(scalar)) {
    if (word > std::uint64_t(std::numeric_limits<std::int64_t>::max())) return false;
    return value = std::int64_t(word), true;
  }
  const unsigned shift = unsigned(64 - 8 * size);
  return value = std::int64_t(word << shift) >> shift, true;
}

// ---- ASCII -----------------------------------------------------------------------------------------------

// The whitespace-separated numbers of an ASCII DataArray, one by one.
class AsciiNumbers {
 public:
  explicit AsciiNumbers(const std::string& text) : text_(text) {}
  // The next token, or false at the end. Tokens of more than 64 characters are refused.
  bool next(std::string& token) {
    while (pos_ < text_.size() && is_space(text_[pos_])) ++pos_;
    if (pos_ >= text_.size()) return false;
    const std::size_t begin = pos_;
    while (pos_ < text_.size() && !is_space(text_[pos_])) ++pos_;
    if (pos_ - begin > 64) fail("a token of " + std::to_string(pos_ - begin) + " characters is not a number");
    token.assign(text_, begin, pos_ - begin);
    return true;
  }
  static bool to_double(const std::string& token, double& value) {
    char* end = nullptr;
    value = std::strtod(token.c_str(), &end);
    return end != token.c_str() && end == token.c_str() + token.size();
  }
  static bool to_integer(const std::string& token, std::int64_t& value) {
    char* end = nullptr;
    errno = 0;
    const long long parsed = std::strtoll(token.c_str(), &end, 10);
    if (end == token.c_str() || end != token.c_str() + token.size() || errno == ERANGE) return false;
    return value = parsed, true;
  }

 private:
  static bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }
  const std::string& text_;
  std::size_t pos_ = 0;
};

// ---- encoded streams: raw bytes or base64 text -----------------------------------------------------------

inline int base64_digit(unsigned char c) {
  if (c >= 'A' && c <= 'Z') return c - 'A';
  if (c >= 'a' && c <= 'z') return c - 'a' + 26;
  if (c >= '0' && c <= '9') return c - '0' + 52;
  if (c == '+') return 62;
  if (c == '/') return 63;
  return -1;
}

// A stream of encoded data: raw bytes (appended raw) or base64 characters (inline binary, appended
// base64) in which every separately encoded part starts at a multiple of 4 characters from its start.
// Positions count encoded units (bytes of raw data, characters of base64).
class Stream {
 public:
  Stream(const unsigned char* data, std::size_t size, bool base64)
      : data_(data), size_(size), base64_(base64) {}
  std::size_t size() const { return size_; }
  // Encoded units that a part of `count` bytes takes.
  std::size_t encoded_length(std::size_t count) const {
    if (!base64_) return count;
    return checked_product(count / 3 + (count % 3 != 0), 4, "a base64 length");
  }
  // The first `count` bytes of the part that starts at `position`, checked to be there.
  Bytes bytes(std::size_t position, std::size_t count) const {
    const std::size_t length = encoded_length(count);
    if (position > size_ || length > size_ - position)
      fail(std::to_string(count) + " bytes declared at " + std::string(base64_ ? "character " : "byte ") +
           std::to_string(position) + " run past the end of the data (" +
           std::to_string(position > size_ ? 0 : size_ - position) + (base64_ ? " characters" : " bytes") +
           " left)");
    if (!base64_) return Bytes(data_ + position, data_ + position + count);
    return decode_base64(data_ + position, length, count);
  }

 private:
  // `count` bytes from `length` base64 characters ('=' padding only at the end of the part).
  static Bytes decode_base64(const unsigned char* text, std::size_t length, std::size_t count) {
    Bytes out;
    out.reserve(count + 2);
    for (std::size_t group = 0; group < length; group += 4) {
      std::uint32_t bits = 0;
      int padding = 0;
      for (int k = 0; k < 4; ++k) {
        const unsigned char c = text[group + k];
        const int digit = base64_digit(c);
        if (c == '=' && group + 4 == length && k >= 2) {
          ++padding;
        } else if (digit < 0 || padding > 0) {
          char shown[8];
          std::snprintf(shown, sizeof shown, c >= 0x20 && c < 0x7f ? "'%c'" : "\\x%02X", c);
          fail(std::string("bad base64 character ") + shown + " at character " + std::to_string(group + k));
        }
        bits = bits << 6 | std::uint32_t(digit < 0 ? 0 : digit);
      }
      for (int k = 0; k < 3 - padding; ++k) out.push_back((unsigned char)(bits >> (16 - 8 * k)));
    }
    if (out.size() < count)
      fail("base64 padding leaves " + std::to_string(out.size()) + " of the " + std::to_string(count) +
           " bytes declared");
    out.resize(count);
    return out;
  }
  const unsigned char* data_;
  std::size_t size_;
  bool base64_;
};

// ---- compressors and headers -----------------------------------------------------------------------------

enum class Compressor { kNone, kZlib, kLz4, kLzma };

inline const char* compressor_name(Compressor compressor) {
  switch (compressor) {
    case Compressor::kZlib:
      return "vtkZLibDataCompressor";
    case Compressor::kLz4:
      return "vtkLZ4DataCompressor";
    case Compressor::kLzma:
      return "vtkLZMADataCompressor";
    default:
      return "none";
  }
}

// The most bytes one compressed byte can become (rounded up): deflate 1032, LZ4 255 (one length byte per
// 255 bytes of a match), xz/LZMA about 7000 (measured: 64 MiB of zeros in 9896 bytes); so a block's
// declared size beyond this times its compressed size is a lie, refused before anything is allocated.
inline std::size_t max_ratio(Compressor compressor) {
  switch (compressor) {
    case Compressor::kZlib:
      return 1032;
    case Compressor::kLz4:
      return 256;
    case Compressor::kLzma:
      return 16384;
    default:
      return 1;
  }
}

// The liblzma decoder's memory limit (VTK's presets need at most 65 MiB; preset 9's dictionary is 64 MiB).
constexpr std::uint64_t kLzmaMemoryLimit = std::uint64_t(128) << 20;

// Decompresses one block of `in_size` bytes into exactly out_size bytes.
inline void decompress_block(Compressor compressor, const unsigned char* in, std::size_t in_size,
                             unsigned char* out, std::size_t out_size) {
  std::size_t produced = 0;
  if (compressor == Compressor::kZlib) {
    uLongf length = uLongf(out_size);
    const int status = ::uncompress(out, &length, in, uLong(in_size));
    if (status == Z_BUF_ERROR)
      fail("zlib data holds more than the " + std::to_string(out_size) + " bytes declared");
    if (status != Z_OK)
      fail(std::string("zlib data is corrupt (") + (status == Z_DATA_ERROR ? "data error" : "error") + ")");
    produced = std::size_t(length);
  } else if (compressor == Compressor::kLz4) {
    if (in_size > std::size_t(LZ4_MAX_INPUT_SIZE) || out_size > std::size_t(std::numeric_limits<int>::max()))
      fail("an LZ4 block larger than LZ4 allows");
    const int length = LZ4_decompress_safe(reinterpret_cast<const char*>(in), reinterpret_cast<char*>(out),
                                           int(in_size), int(out_size));
    if (length < 0)
      fail("LZ4 data is corrupt or holds more than the " + std::to_string(out_size) + " bytes declared");
    produced = std::size_t(length);
  } else {
    std::uint64_t memory_limit = kLzmaMemoryLimit;
    std::size_t in_pos = 0;
    const lzma_ret status =
        lzma_stream_buffer_decode(&memory_limit, 0, nullptr, in, &in_pos, in_size, out, &produced, out_size);
    if (status == LZMA_BUF_ERROR)
      fail("LZMA data is truncated or holds more than the " + std::to_string(out_size) + " bytes declared");
    if (status == LZMA_MEMLIMIT_ERROR) fail("LZMA data needs more than 128 MiB to decode");
    if (status != LZMA_OK) fail("LZMA data is corrupt (liblzma error " + std::to_string(int(status)) + ")");
  }
  if (produced != out_size)
    fail(std::string(compressor_name(compressor)) + " block holds " + std::to_string(produced) +
         " bytes, its header declares " + std::to_string(out_size));
}

// How binary data is laid out in one file (the VTKFile element's attributes).
struct Encoding {
  bool big_endian = false;
  std::size_t header_size = 4;  // UInt32 or UInt64 header words
  Compressor compressor = Compressor::kNone;
};

// The header words at `position` of the stream (raw: read in place; base64: its own part, or the first
// words of the part it shares with uncompressed data).
inline std::vector<std::uint64_t> header_words(const Stream& stream, std::size_t position, std::size_t words,
                                               const Encoding& encoding) {
  const Bytes raw = stream.bytes(position, checked_product(words, encoding.header_size, "a header"));
  std::vector<std::uint64_t> out(words);
  for (std::size_t w = 0; w < words; ++w)
    out[w] = load_word(raw.data() + w * encoding.header_size, encoding.header_size, encoding.big_endian);
  return out;
}

inline std::size_t word_as_size(std::uint64_t word, const char* what) {
  if (word > std::numeric_limits<std::size_t>::max())
    fail(std::string(what) + " " + std::to_string(word) + " is too large");
  return std::size_t(word);
}

// The bytes of one binary DataArray whose data starts at `position` of the stream: its header checked
// against what follows (uncompressed: the byte count fits; compressed: the blocks fit, and every block's
// declared size is within the compressor's ratio of its compressed size), then decompressed.
inline Bytes binary_data(const Stream& stream, std::size_t position, const Encoding& encoding) {
  const std::size_t word = encoding.header_size;
  if (encoding.compressor == Compressor::kNone) {
    const std::size_t count = word_as_size(header_words(stream, position, 1, encoding)[0], "the byte count");
    if (count > stream.size())
      fail("the header declares " + std::to_string(count) + " bytes, more than the data holds");
    Bytes both = stream.bytes(position, checked_sum(word, count, "the data size"));
    return Bytes(both.begin() + std::ptrdiff_t(word), both.end());
  }
  const std::size_t blocks = word_as_size(header_words(stream, position, 1, encoding)[0], "the block count");
  if (blocks > stream.size() / word)
    fail("the header declares " + std::to_string(blocks) + " compressed blocks, more than the data holds");
  const std::vector<std::uint64_t> header = header_words(stream, position, 3 + blocks, encoding);
  const std::size_t block_size = word_as_size(header[1], "the block size");
  const std::size_t last_size =
      header[2] == 0 ? block_size : word_as_size(header[2], "the last block's size");
  if (blocks == 0) return {};
  if (last_size > block_size)
    fail("the last block's size " + std::to_string(last_size) + " exceeds the block size " +
         std::to_string(block_size));
  std::size_t compressed_total = 0;
  for (std::size_t b = 0; b < blocks; ++b) {
    const std::size_t compressed = word_as_size(header[3 + b], "a compressed size");
    if (compressed > stream.size())
      fail("block " + std::to_string(b) + " declares " + std::to_string(compressed) +
           " compressed bytes, more than the data holds");
    const std::size_t plain = b + 1 == blocks ? last_size : block_size;
    if (plain / max_ratio(encoding.compressor) > compressed)
      fail("block " + std::to_string(b) + " declares " + std::to_string(plain) + " bytes from " +
           std::to_string(compressed) + " compressed ones, beyond " + compressor_name(encoding.compressor) +
           "'s ratio of " + std::to_string(max_ratio(encoding.compressor)));
    compressed_total = checked_sum(compressed_total, compressed, "the compressed size");
  }
  const std::size_t data_position = checked_sum(
      position, stream.encoded_length(checked_product(3 + blocks, word, "a header")), "a position");
  const Bytes compressed = stream.bytes(data_position, compressed_total);
  const std::size_t total =
      checked_sum(checked_product(blocks - 1, block_size, "the data size"), last_size, "the data size");
  Bytes out(total);
  std::size_t in = 0, done = 0;
  for (std::size_t b = 0; b < blocks; ++b) {
    const std::size_t compressed_size = std::size_t(header[3 + b]);
    const std::size_t plain = b + 1 == blocks ? last_size : block_size;
    try {
      decompress_block(encoding.compressor, compressed.data() + in, compressed_size, out.data() + done,
                       plain);
    } catch (const std::runtime_error& error) {
      fail("block " + std::to_string(b) + " of " + std::to_string(blocks) + ": " + error.what());
    }
    in += compressed_size, done += plain;
  }
  return out;
}

}  // namespace egk_vtk_xml
