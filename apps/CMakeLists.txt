# One CLI; every apps/cmd_*.cc registers its subcommand (see apps/command_registry.h).
file(GLOB UL_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_executable(urbanlabel ${UL_APP_SOURCES})
ul_defaults(urbanlabel)
target_link_libraries(urbanlabel PRIVATE ul_engine CLI11::CLI11)
