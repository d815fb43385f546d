# The Python module `flow4d` (pybind11 from Debian's pybind11-dev): numpy arrays in and out, over the
# public C++ API only. Built into build/python/; `cmake --install` puts it in the prefix's dist-packages.
# Debian's interpreter is the one with numpy and pytest; another python3 first on PATH is not used.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(WARNING "pybind11 not found (apt-get install pybind11-dev): the Python module is not built")
  return()
endif()

pybind11_add_module(flow4d_python
  module.cpp
  arrays.cpp
  bind_engine.cpp
  bind_tools.cpp
  bind_train.cpp
  bind_commands.cpp
)
set_target_properties(flow4d_python PROPERTIES OUTPUT_NAME flow4d LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python
  INSTALL_RPATH "$ORIGIN/../..")
target_link_libraries(flow4d_python PRIVATE flow4d_tools)

set(FLOW4D_PYTHON_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/python3/dist-packages CACHE PATH
  "where cmake --install puts the Python module, relative to the prefix")
install(TARGETS flow4d_python LIBRARY DESTINATION ${FLOW4D_PYTHON_INSTALL_DIR})
