# The LIGGGHTS round trip (dem export --liggghts, mpirun -np 2 liggghts, dem import).
milltwin_test(test_liggghts SOURCES test_liggghts.cpp LIBS milltwin::liggghts nlohmann_json::nlohmann_json)
add_dependencies(test_liggghts milltwin)
