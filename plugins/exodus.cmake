# The Exodus II reader plugin: the only room that includes exodusII.h (Debian: libexodusii-dev, netCDF
# underneath).
find_path(EGK_EXODUS_INCLUDE_DIR exodusII.h)
find_library(EGK_EXODUS_LIBRARY exoIIv2c)
find_library(EGK_NETCDF_LIBRARY netcdf)
if(EGK_EXODUS_INCLUDE_DIR AND EGK_EXODUS_LIBRARY AND EGK_NETCDF_LIBRARY)
  egk_add_plugin(exodus_reader plugins/read_exodus.cpp)
  target_include_directories(egk_plugin_exodus_reader SYSTEM PRIVATE ${EGK_EXODUS_INCLUDE_DIR})
  target_link_libraries(egk_plugin_exodus_reader PRIVATE ${EGK_EXODUS_LIBRARY} ${EGK_NETCDF_LIBRARY})
else()
  message(FATAL_ERROR "libexodusii not found: the Exodus II reader needs Debian's libexodusii-dev (run ./setup.sh)")
endif()
