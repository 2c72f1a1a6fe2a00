# The run queue against milltwin processes and a real one-node Slurm (slurm_cluster.sh).
milltwin_test(test_runqueue SOURCES test_runqueue.cpp LIBS milltwin::runqueue nlohmann_json::nlohmann_json)
add_dependencies(test_runqueue milltwin)
