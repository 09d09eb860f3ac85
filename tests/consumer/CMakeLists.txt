# An out-of-tree C program that finds an installed egk with find_package(egk CONFIG) (tests/install_check.sh).
cmake_minimum_required(VERSION 3.20)
project(egk_consumer C)
find_package(egk 0.2 CONFIG REQUIRED)
add_executable(consumer consumer.c)
target_link_libraries(consumer PRIVATE egk::egk)
