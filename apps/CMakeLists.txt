file(GLOB nudge_cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/nudge/*.cpp)
add_executable(nudge ${nudge_cli_sources})
target_link_libraries(nudge PRIVATE nudge::eval CLI11::CLI11 nlohmann_json::nlohmann_json
                                    opencv_imgproc opencv_imgcodecs)
nudge_set_warnings(nudge)
install(TARGETS nudge EXPORT nudgeTargets)
