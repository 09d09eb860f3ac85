"""The ctypes Structures are egk.h's structs: every field's offset and every struct's size as the C
compiler lays them out (a C program compiled here from egk.h), the sizes pinned by
tests/test_abi_layout.c, and the struct_size the library's default functions set."""

import ctypes
import os
import re
import subprocess


import egk
from egk import _lib

HERE = os.path.dirname(os.path.abspath(__file__))


def c_layout(include_dir, tmp_path):
    """{struct: (sizeof, {field: offsetof})} printed by a C program built against egk.h."""
    lines = ["#include <egk/egk.h>", "#include <stddef.h>", "#include <stdio.h>", "int main(void) {"]
    for name, struct in _lib.STRUCTS.items():
        lines.append('  printf("%s sizeof %%zu\\n", sizeof(%s));' % (name, name))
        for field, _ in struct._fields_:
            lines.append('  printf("%s %s %%zu\\n", offsetof(%s, %s));' % (name, field, name, field))
    lines += ["  return 0;", "}"]
    source = tmp_path / "layout.c"
    source.write_text("\n".join(lines) + "\n")
    program = tmp_path / "layout"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Werror", "-I", include_dir, str(source), "-o", str(program)],
                   check=True)
    layout = {}
    for line in subprocess.run([str(program)], check=True, capture_output=True, text=True).stdout.splitlines():
        struct, field, value = line.split()
        size, offsets = layout.setdefault(struct, [None, {}])
        if field == "sizeof":
            layout[struct][0] = int(value)
        else:
            offsets[field] = int(value)
    return layout


def test_fields_and_sizes_match_the_c_compiler(include_dir, tmp_path):
    layout = c_layout(include_dir, tmp_path)
    assert set(layout) == set(_lib.STRUCTS)
    for name, struct in _lib.STRUCTS.items():
        size, offsets = layout[name]
        assert ctypes.sizeof(struct) == size, name
        for field, _ in struct._fields_:
            assert getattr(struct, field).offset == offsets[field], (name, field)


def test_sizes_pinned_by_the_abi_lock():
    text = open(os.path.join(HERE, "..", "test_abi_layout.c")).read()
    pinned = dict(re.findall(r"PIN\(sizeof\((egk_\w+)\) == (\d+)\)", text))
    checked = 0
    for name, struct in _lib.STRUCTS.items():
        if name in pinned:
            assert ctypes.sizeof(struct) == int(pinned[name]), name
            checked += 1
    assert checked >= 11
    for struct, field, offset in re.findall(r"PIN\(offsetof\((egk_\w+), (\w+)\) == (\d+)\)", text):
        if struct in _lib.STRUCTS:
            assert getattr(_lib.STRUCTS[struct], field).offset == int(offset), (struct, field)


def test_default_functions_set_the_struct_size():
    for struct in _lib._DEFAULTS:
        options = _lib.defaults(struct)  # raises if struct_size differs
        assert options.struct_size == ctypes.sizeof(struct)


def test_kernel_dtype_is_the_struct():
    assert egk.KERNEL_DTYPE.itemsize == ctypes.sizeof(_lib.Kernel) == 296
    assert egk.KERNEL_DTYPE.fields["coefficient"][1] == _lib.Kernel.coefficient.offset


def test_library_is_the_configured_one():
    assert os.path.exists(egk.library_path)
    assert os.path.basename(egk.library_path).startswith("libegk.so.")


def test_the_package_imports_in_blender(tmp_path):
    """Blender 3.4 (Debian) runs its own Python 3.11 with Debian's numpy: the package imports there and
    fits."""
    blender = "/usr/bin/blender"
    assert os.path.exists(blender), "Debian's blender is not installed (setup.sh installs it)"
    package_parent = os.path.dirname(os.path.dirname(egk.__file__))
    script = tmp_path / "fit.py"
    script.write_text(
        "import sys\nsys.path.insert(0, %r)\nimport numpy, egk\n"
        "p = numpy.random.default_rng(2).random((50, 3))\n"
        "print('EGK-IN-BLENDER', egk.version, len(egk.fit(p, p[:, 0], threads=1)))\n" % package_parent)
    result = subprocess.run([blender, "-b", "--factory-startup", "--python", str(script)], capture_output=True,
                            text=True, timeout=300)
    assert "EGK-IN-BLENDER %s 50" % egk.version in result.stdout, result.stdout + result.stderr
