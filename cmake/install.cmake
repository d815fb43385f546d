# The installable package: `cmake --install build --prefix P` puts the two libraries, the public headers
# and flow4dConfig.cmake under P, and a consumer writes find_package(flow4d) and links flow4d::flow4d
# (the engine) or flow4d::tools (file formats and metrics too). Shaders are embedded in the library, so
# nothing else is needed beside it.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

install(TARGETS flow4d flow4d_tools EXPORT flow4dTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS flow4d_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/flow4d DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
install(FILES ${PROJECT_BINARY_DIR}/include/flow4d/version.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/flow4d)
# flow4d submit's Arrow tools; their node_modules come from `npm ci --prefix <datadir>/flow4d/arrow`.
install(FILES ${PROJECT_SOURCE_DIR}/tools/arrow/package.json ${PROJECT_SOURCE_DIR}/tools/arrow/package-lock.json
  ${PROJECT_SOURCE_DIR}/tools/arrow/write_feather.mjs ${PROJECT_SOURCE_DIR}/tools/arrow/read_feather.mjs
  DESTINATION ${CMAKE_INSTALL_DATADIR}/flow4d/arrow)
# The weights `flow4d demo` runs by default (docs/training.md).
install(DIRECTORY ${PROJECT_SOURCE_DIR}/tools/weights/ DESTINATION ${CMAKE_INSTALL_DATADIR}/flow4d/weights
  FILES_MATCHING PATTERN "*.safetensors")
install(EXPORT flow4dTargets NAMESPACE flow4d:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/flow4d)

configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/flow4dConfig.cmake.in
  ${PROJECT_BINARY_DIR}/flow4dConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/flow4d)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/flow4dConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/flow4dConfig.cmake ${PROJECT_BINARY_DIR}/flow4dConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/flow4d)
