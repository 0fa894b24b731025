# 8051 programs built with SDCC. Until the SS-411 firmware exists this holds the demo.

# Off-line fitting of the rational peak model (eq. 18) to the board's simulated line.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fit/CMakeLists.txt)
  add_subdirectory(fit)
endif()
