# ss411_cal: calibration and validation on the test rig (docs/CALIBRATION.md).
# Optional: needs Eigen 3 (Debian libeigen3-dev) for its LevenbergMarquardt.
find_package(Eigen3 3.3 NO_MODULE QUIET)
if(NOT Eigen3_FOUND)
  message(STATUS "ss411_cal: Eigen 3 not found (Debian: libeigen3-dev), the calibration tool is not built")
  set(ISS8051_HAVE_CAL OFF PARENT_SCOPE)
  return()
endif()
set(ISS8051_HAVE_CAL ON PARENT_SCOPE)

add_library(ss411_calibration STATIC calibration.cpp)
target_include_directories(ss411_calibration PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ss411_calibration PUBLIC iss8051_ss411 Eigen3::Eigen fmt::fmt)

add_executable(ss411_cal ss411_cal.cpp)
target_link_libraries(ss411_cal PRIVATE ss411_calibration ss411_reference peak_fit CLI11::CLI11 nlohmann_json::nlohmann_json)
install(TARGETS ss411_cal RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
