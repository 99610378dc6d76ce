# boomdamp_can: the bus table generated from the DBC, the codec, receive supervision and bus load.

# Debian's interpreter on purpose: a pyenv or venv python first on PATH would make the generated
# header depend on whoever configured the tree.
find_program(BOOMDAMP_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)

set(BOOMDAMP_CAN_DBC ${BOOMDAMP_ASSETS_DIR}/can/boomdamp.dbc CACHE INTERNAL "The bus DBC")
set(BOOMDAMP_CAN_GENERATOR ${CMAKE_CURRENT_SOURCE_DIR}/gen_can_messages.py
    CACHE INTERNAL "Generates messages.gen.hpp from the DBC")
set(gen_dir ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(gen_header ${gen_dir}/boomdamp/can/messages.gen.hpp)

add_custom_command(
  OUTPUT ${gen_header}
  COMMAND ${BOOMDAMP_PYTHON3} ${BOOMDAMP_CAN_GENERATOR}
          --dbc ${BOOMDAMP_CAN_DBC} --out ${gen_header}
  DEPENDS ${BOOMDAMP_CAN_DBC} ${BOOMDAMP_CAN_GENERATOR}
  COMMENT "Generating boomdamp/can/messages.gen.hpp from boomdamp.dbc"
  VERBATIM)
# A named target so that anything including the header (through boomdamp_can) is ordered after it.
add_custom_target(boomdamp_can_generate DEPENDS ${gen_header})

add_library(boomdamp_can STATIC
  src/bus_load.cpp
  src/codec.cpp
  src/rx_monitor.cpp)
add_dependencies(boomdamp_can boomdamp_can_generate)
target_include_directories(boomdamp_can PUBLIC
  ${CMAKE_CURRENT_SOURCE_DIR}/include
  ${gen_dir})
target_link_libraries(boomdamp_can PUBLIC boomdamp_shared)
