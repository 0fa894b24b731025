include(GoogleTest)

file(GLOB CORE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/iss8051/*_test.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/peripherals/*_test.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/firmware/*_test.cpp)
# firmware/float/fsmul.c is also the host build of the project's C float multiply.
add_executable(iss8051_tests ${CORE_TEST_SOURCES} support/asm.cpp
               ${PROJECT_SOURCE_DIR}/firmware/float/fsmul.c)
target_include_directories(iss8051_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(iss8051_tests PRIVATE iss8051_sim GTest::gtest GTest::gtest_main)
target_compile_definitions(iss8051_tests PRIVATE
  ISS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  ISS_BINARY_DIR="${PROJECT_BINARY_DIR}")
gtest_discover_tests(iss8051_tests DISCOVERY_TIMEOUT 60)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/diff/CMakeLists.txt)
  add_subdirectory(diff)
endif()

# The SS-411 firmware on the 800-frame regression set against the host reference.
add_test(NAME ss411_regression
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/firmware/ss411_regression.py
                 --iss $<TARGET_FILE:iss8051> --ref $<TARGET_FILE:ss411_ref>
                 --image ${SS411_ASM_IHX} --frames ${PROJECT_SOURCE_DIR}/traces/regression_800.frames)
set_tests_properties(ss411_regression PROPERTIES TIMEOUT 900)
add_dependencies(iss8051_tests ss411_firmware)

# CI gate for the SS-411 firmware: 20 frames of the regression set against the committed
# budget (firmware/ss411.budget.json). The run ends at its cycle limit (status 3, the
# firmware loops forever); a broken budget gives status 6 and fails the test.
add_test(NAME ss411_budget
         COMMAND ${Python3_EXECUTABLE} -c "import subprocess, sys; rc = subprocess.run(sys.argv[1:]).returncode; sys.exit(0 if rc in (0, 3) else 1)"
                 $<TARGET_FILE:iss8051> run ${SS411_ASM_IHX} --frames ${PROJECT_SOURCE_DIR}/traces/regression_800.frames
                 --frame-period 0.15 --max-cycles 147000000 --quiet
                 --budget ${PROJECT_SOURCE_DIR}/firmware/ss411.budget.json)
