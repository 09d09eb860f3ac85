# The VTK XML reader plugin (plugins/read_vtk_xml.cpp): expat parses the XML; zlib, LZ4 and liblzma
# decompress VTK's compressed blocks (Debian: libexpat1-dev zlib1g-dev liblz4-dev liblzma-dev).
find_package(EXPAT REQUIRED)
find_package(ZLIB REQUIRED)
find_package(LibLZMA REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(EGK_LZ4 REQUIRED IMPORTED_TARGET liblz4)
egk_add_plugin(vtk_xml_reader plugins/read_vtk_xml.cpp)
target_link_libraries(egk_plugin_vtk_xml_reader PRIVATE EXPAT::EXPAT ZLIB::ZLIB LibLZMA::LibLZMA PkgConfig::EGK_LZ4)
