# Install the libraries, headers and a CMake package config: find_package(cml).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(cml_export_targets cml cml_io)
if(TARGET cml_sim)
  list(APPEND cml_export_targets cml_sim)
endif()
install(TARGETS ${cml_export_targets} EXPORT cmlTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/cml DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT cmlTargets NAMESPACE cml:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cml)
configure_package_config_file(cmake/cmlConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/cmlConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cml)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/cmlConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/cmlConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/cmlConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cml)
