// The element tree of a VTK XML file (read by plugins/read_vtk_xml.cpp), parsed by expat. The content of
// <AppendedData> is cut out before parsing: raw appended data is not XML. It starts after the `_` that
// follows the element's start tag and ends at the last </AppendedData>; expat parses the file without it.
// DOCTYPE and entity declarations (which VTK never writes) are refused, so no entity can expand.
#pragma once
#include <expat.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace egk_vtk_xml {

struct Element {
  std::string name;
  std::vector<std::pair<std::string, std::string>> attributes;
  std::vector<std::size_t> children;  // indices into Tree::elements, in file order
  std::string text;                   // the character data of DataArray elements (others: not kept)
  unsigned long line = 0;
  const std::string* attribute(const char* key) const {
    for (const auto& entry : attributes)
      if (entry.first == key) return &entry.second;
    return nullptr;
  }
};

struct Tree {
  std::vector<Element> elements;  // elements[0] is the root
  bool has_appended = false;
  std::string appended_encoding;            // the AppendedData element's encoding attribute
  const unsigned char* appended = nullptr;  // its data (after the `_`), in the file's bytes
  std::size_t appended_size = 0;
  const Element& root() const { return elements.front(); }
  // The children of `parent` named `name`, in file order.
  std::vector<const Element*> children(const Element& parent, const char* name) const {
    std::vector<const Element*> out;
    for (std::size_t c : parent.children)
      if (elements[c].name == name) out.push_back(&elements[c]);
    return out;
  }
  const Element* child(const Element& parent, const char* name) const {
    for (std::size_t c : parent.children)
      if (elements[c].name == name) return &elements[c];
    return nullptr;
  }
};

namespace detail {

struct ParseState {
  Tree* tree;
  XML_Parser parser;
  std::vector<std::size_t> open;  // the elements being parsed, innermost last
  std::string refusal;            // why a handler stopped the parser
};

inline void start_element(void* data, const XML_Char* name, const XML_Char** attributes) {
  auto& state = *static_cast<ParseState*>(data);
  Tree& tree = *state.tree;
  if (state.open.empty() && !tree.elements.empty()) return;  // expat refuses a second root itself
  Element element;
  element.name = name;
  element.line = (unsigned long)XML_GetCurrentLineNumber(state.parser);
  for (const XML_Char** a = attributes; a[0] && a[1]; a += 2) element.attributes.emplace_back(a[0], a[1]);
  tree.elements.push_back(std::move(element));
  const std::size_t index = tree.elements.size() - 1;
  if (!state.open.empty()) tree.elements[state.open.back()].children.push_back(index);
  state.open.push_back(index);
}

inline void end_element(void* data, const XML_Char*) {
  auto& state = *static_cast<ParseState*>(data);
  if (!state.open.empty()) state.open.pop_back();
}

inline void character_data(void* data, const XML_Char* text, int length) {
  auto& state = *static_cast<ParseState*>(data);
  if (state.open.empty()) return;
  Element& element = state.tree->elements[state.open.back()];
  if (element.name == "DataArray") element.text.append(text, std::size_t(length));
}

inline void refuse(ParseState& state, const char* what) {
  if (state.refusal.empty()) state.refusal = what;
  XML_StopParser(state.parser, XML_FALSE);
}

inline void doctype(void* data, const XML_Char*, const XML_Char*, const XML_Char*, int) {
  refuse(*static_cast<ParseState*>(data), "a DOCTYPE declaration (VTK XML files have none)");
}

inline void entity(void* data, const XML_Char*, int, const XML_Char*, int, const XML_Char*, const XML_Char*,
                   const XML_Char*, const XML_Char*) {
  refuse(*static_cast<ParseState*>(data), "an entity declaration (VTK XML files have none)");
}

// Where the appended data lies: [begin, end) of the bytes, and the part of the file expat reads
// ([0, xml_head) then [xml_tail, size)). False when the file has no <AppendedData.
inline bool locate_appended(const std::vector<unsigned char>& bytes, std::size_t& begin, std::size_t& end,
                            std::size_t& xml_head, std::size_t& xml_tail) {
  static const char open_tag[] = "<AppendedData", close_tag[] = "</AppendedData>";
  const auto first = std::search(bytes.begin(), bytes.end(), open_tag, open_tag + sizeof open_tag - 1);
  if (first == bytes.end()) return false;
  const auto tag_end = std::find(first, bytes.end(), '>');
  if (tag_end == bytes.end()) throw std::runtime_error("the <AppendedData start tag does not end");
  auto underscore = tag_end + 1;
  while (underscore != bytes.end() &&
         (*underscore == ' ' || *underscore == '\t' || *underscore == '\n' || *underscore == '\r'))
    ++underscore;
  if (*(tag_end - 1) == '/') {  // <AppendedData/>: no data
    begin = end = xml_head = xml_tail = std::size_t(tag_end + 1 - bytes.begin());
    return true;
  }
  if (underscore == bytes.end() || *underscore != '_')
    throw std::runtime_error("the AppendedData element's data does not start with '_'");
  const auto last = std::find_end(underscore, bytes.end(), close_tag, close_tag + sizeof close_tag - 1);
  if (last == bytes.end()) throw std::runtime_error("no </AppendedData> after the appended data");
  xml_head = std::size_t(underscore - bytes.begin());
  begin = xml_head + 1;
  end = xml_tail = std::size_t(last - bytes.begin());
  return true;
}

inline void feed(XML_Parser parser, const unsigned char* data, std::size_t size, bool last) {
  constexpr std::size_t kChunk = 1 << 30;  // XML_Parse takes an int length
  do {
    const std::size_t part = std::min(size, kChunk);
    const bool final_part = last && part == size;
    if (XML_Parse(parser, reinterpret_cast<const char*>(data), int(part), final_part) != XML_STATUS_OK)
      return;
    data += part, size -= part;
  } while (size > 0);
}

}  // namespace detail

// Parses the file's bytes (which the tree's appended data points into); throws std::runtime_error with
// expat's message and line.
inline Tree parse_tree(const std::vector<unsigned char>& bytes) {
  Tree tree;
  std::size_t begin = 0, end = 0, xml_head = bytes.size(), xml_tail = bytes.size();
  if (detail::locate_appended(bytes, begin, end, xml_head, xml_tail)) {
    tree.has_appended = true;
    tree.appended = bytes.data() + begin;
    tree.appended_size = end - begin;
  }
  struct ParserHandle {
    XML_Parser parser;
    ~ParserHandle() {
      if (parser) XML_ParserFree(parser);
    }
  } handle{XML_ParserCreate(nullptr)};
  if (!handle.parser) throw std::bad_alloc();
  detail::ParseState state{&tree, handle.parser, {}, {}};
  XML_SetUserData(handle.parser, &state);
  XML_SetElementHandler(handle.parser, detail::start_element, detail::end_element);
  XML_SetCharacterDataHandler(handle.parser, detail::character_data);
  XML_SetStartDoctypeDeclHandler(handle.parser, detail::doctype);
  XML_SetEntityDeclHandler(handle.parser, detail::entity);
  detail::feed(handle.parser, bytes.data(), xml_head, false);
  if (XML_GetErrorCode(handle.parser) == XML_ERROR_NONE)
    detail::feed(handle.parser, bytes.data() + xml_tail, bytes.size() - xml_tail, true);
  const XML_Error error = XML_GetErrorCode(handle.parser);
  if (!state.refusal.empty())
    throw std::runtime_error("line " + std::to_string(XML_GetCurrentLineNumber(handle.parser)) + ": " +
                             state.refusal);
  if (error != XML_ERROR_NONE)
    throw std::runtime_error("not well-formed XML: line " +
                             std::to_string(XML_GetCurrentLineNumber(handle.parser)) + ": " +
                             XML_ErrorString(error));
  if (tree.elements.empty()) throw std::runtime_error("no XML element");
  for (const Element& element : tree.elements)
    if (element.name == "AppendedData") {
      const std::string* encoding = element.attribute("encoding");
      tree.appended_encoding = encoding ? *encoding : "";
    }
  return tree;
}

}  // namespace egk_vtk_xml
