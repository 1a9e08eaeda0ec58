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
# STABLE_ABI is left off: the extension ships one wheel per Python of Blender (cp311 for
# 4.2-5.0, cp313 for 5.1 and later), because Blender's installer reads an abi3 wheel beside
# a cp311 one as "3.11 only" and refuses the extension on 3.13.
nanobind_add_module(_core NB_STATIC ${HYVOL_CORE_SOURCES})
target_include_directories(_core PRIVATE src)
target_link_libraries(_core PRIVATE OpenMP::OpenMP_CXX ${CMAKE_DL_LIBS})
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(_core PRIVATE -O3 -Wall -Wextra -Wno-unused-parameter)
endif()
install(TARGETS _core LIBRARY DESTINATION hyvol)

# The Warp CPU kernels compiled ahead of time, so a fresh process renders its first CPU
# frame without compiling. Needs Warp in the build environment; without it they compile
# at first use as before.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import warp; print(warp.__version__)"
  RESULT_VARIABLE HYVOL_WARP_RC OUTPUT_VARIABLE HYVOL_WARP_VERSION
  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(HYVOL_WARP_RC EQUAL 0)
  set(HYVOL_AOT_DIR "${CMAKE_CURRENT_BINARY_DIR}/warp_aot")
  add_custom_command(
    OUTPUT "${HYVOL_AOT_DIR}/${HYVOL_WARP_VERSION}/stamp"
    # Warp's own cache stays in the build folder, not the builder's home.
    COMMAND "${CMAKE_COMMAND}" -E env "WARP_CACHE_PATH=${CMAKE_CURRENT_BINARY_DIR}/warp_cache"
            "${Python_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/warp_aot_build.py" "${HYVOL_AOT_DIR}"
            "$<TARGET_FILE:_core>"
    COMMAND "${CMAKE_COMMAND}" -E touch "${HYVOL_AOT_DIR}/${HYVOL_WARP_VERSION}/stamp"
    DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/hyvol/rendering/warp_kernels.py" "${CMAKE_CURRENT_SOURCE_DIR}/warp_aot_build.py"
            _core
    COMMENT "hyvol: compiling the Warp CPU kernels (Warp ${HYVOL_WARP_VERSION}) ahead of time")
  add_custom_target(warp_aot ALL DEPENDS "${HYVOL_AOT_DIR}/${HYVOL_WARP_VERSION}/stamp")
  install(DIRECTORY "${HYVOL_AOT_DIR}/" DESTINATION hyvol/rendering/warp_aot PATTERN stamp EXCLUDE)
else()
  message(STATUS "hyvol: Warp is not importable at build time: the CPU kernels compile at first use")
endif()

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
