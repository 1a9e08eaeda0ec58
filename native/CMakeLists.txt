cmake_minimum_required(VERSION 3.18...3.30)
project(hyvol LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

find_package(Python 3.10 COMPONENTS Interpreter Development.Module REQUIRED)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)

file(GLOB HYVOL_CORE_SOURCES CONFIGURE_DEPENDS src/*.cpp)
# NB_STATIC: libnanobind is linked into the module, so the wheel carries one .so per module.
# STABLE_ABI is left off: Blender's bundled Python and ours are both CPython 3.11+.
nanobind_add_module(_core NB_STATIC ${HYVOL_CORE_SOURCES})
target_include_directories(_core PRIVATE src)
target_link_libraries(_core PRIVATE OpenMP::OpenMP_CXX)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(_core PRIVATE -O3 -Wall -Wextra -Wno-unused-parameter)
endif()
install(TARGETS _core LIBRARY DESTINATION hyvol)

# The CUDA engine is optional: without a CUDA compiler the package still builds and
# renders on the CPU (Warp). HYVOL_CUDA=OFF skips it even where nvcc exists.
option(HYVOL_CUDA "Build the CUDA ray marcher when a CUDA compiler is found" ON)
if(HYVOL_CUDA AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/cuda/CMakeLists.txt")
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    add_subdirectory(cuda)
  else()
    message(STATUS "hyvol: no CUDA compiler found, building the CPU engine only")
  endif()
endif()
