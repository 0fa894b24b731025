# The SS-411 firmware (SDCC) and its off-line reference (host compiler).

set(SS411_ALGO_DIR ${CMAKE_CURRENT_SOURCE_DIR}/algo)
# The rational peak model's coefficients come from the fitting tool (firmware/fit).
set(SS411_ALGO_INCLUDES ${SS411_ALGO_DIR})
if(NOT EXISTS ${SS411_ALGO_DIR}/peak_model_coeffs.h)
  list(APPEND SS411_ALGO_INCLUDES ${PROJECT_BINARY_DIR}/fw_provisional)
endif()

add_subdirectory(host)

# Off-line fitting of the rational peak model (eq. 18) to the board's simulated line.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fit/CMakeLists.txt)
  add_subdirectory(fit)
endif()
