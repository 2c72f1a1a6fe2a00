# milltwin::dem — the discrete element engine (Hertz–Mindlin with rolling friction,
# energy and event accounting). Links no Boost, SQLite or Modbus.
find_package(OpenMP REQUIRED COMPONENTS CXX)
add_library(milltwin_dem
  src/material.cpp
  src/geometry.cpp
  src/accounting.cpp
  src/simulation.cpp
  src/stepper.cpp
  src/team.cpp
  src/contact_list.cpp
  src/bodies.cpp
  src/neighbours.cpp
  src/rebuild.cpp
  src/forces.cpp
  src/books.cpp
  src/integrator.cpp
  src/scenes.cpp
  src/verification.cpp
  src/output.cpp
  src/snapshot.cpp
  src/sink.cpp
  src/profile.cpp
  src/partition.cpp
  src/ball_state_file.cpp)
add_library(milltwin::dem ALIAS milltwin_dem)
target_include_directories(milltwin_dem PUBLIC include)
target_link_libraries(milltwin_dem PUBLIC milltwin::base OpenMP::OpenMP_CXX)
