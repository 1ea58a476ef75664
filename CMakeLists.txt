# Builds the compiled FRI core (src/fri_core/; robot_clock.cpp is fri-sim's tick clock) as the Python extension
# drake_energy_ctrl.stations.fri._core (nanobind), and optionally the standalone
# fuzz driver (-DFRI_CORE_FUZZ=ON: AddressSanitizer + UBSan, no Python).
# `pip install .` runs it through scikit-build-core (pyproject.toml).
cmake_minimum_required(VERSION 3.18...3.31)
project(fri_core LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

# Where the extension lands inside the package (the FRI wire-protocol package).
set(FRI_CORE_DESTINATION "drake_energy_ctrl/stations/fri" CACHE STRING "install folder of the _core module")
option(FRI_CORE_PYTHON "build the Python extension" ON)
option(FRI_CORE_FUZZ "build the standalone fuzz driver with ASan + UBSan" OFF)

set(FRI_CORE_SOURCES src/fri_core/wire.cpp src/fri_core/session.cpp)
set(FRI_CORE_WARNINGS -Wall -Wextra -Wno-unused-parameter)

if(FRI_CORE_PYTHON)
  find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module)
  execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
  find_package(nanobind CONFIG REQUIRED)
  find_package(Threads REQUIRED)
  nanobind_add_module(_core NB_STATIC src/fri_core/bindings.cpp src/fri_core/core.cpp
                     src/fri_core/robot_clock.cpp ${FRI_CORE_SOURCES})
  target_compile_options(_core PRIVATE ${FRI_CORE_WARNINGS})
  target_link_libraries(_core PRIVATE Threads::Threads)
  install(TARGETS _core LIBRARY DESTINATION ${FRI_CORE_DESTINATION})
endif()

if(FRI_CORE_FUZZ)
  add_executable(fri_core_fuzz src/fri_core/fuzz.cpp ${FRI_CORE_SOURCES})
  target_compile_options(fri_core_fuzz PRIVATE ${FRI_CORE_WARNINGS} -O1 -g -fno-omit-frame-pointer
                         -fsanitize=address,undefined -fno-sanitize-recover=all)
  target_link_options(fri_core_fuzz PRIVATE -fsanitize=address,undefined)
endif()
