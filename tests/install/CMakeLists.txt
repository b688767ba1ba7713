# The consumer of tests/install/consumer.c built through the installed CMake
# package, as a user's project would (tools/install-check.sh configures it
# with CMAKE_PREFIX_PATH at a DESTDIR install).
cmake_minimum_required(VERSION 3.16)
project(aces_consumer C)

# The version the check asks for (a compatible one, or one that must be
# refused); ACES_USE_STATIC_LIBS selects libaces.a for aces::aces.
set(ACES_REQUESTED_VERSION "" CACHE STRING "version passed to find_package(aces)")
find_package(aces ${ACES_REQUESTED_VERSION} REQUIRED)

add_executable(consumer consumer.c)
set_target_properties(consumer PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(consumer PRIVATE -Wall -Wextra -Werror -pedantic)
target_link_libraries(consumer PRIVATE aces::aces)
