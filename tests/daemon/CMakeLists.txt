milltwin_test(test_daemon SOURCES test_daemon.cpp test_settings_paths.cpp LIBS milltwin::daemon milltwin::twin SQLite::SQLite3 nlohmann_json::nlohmann_json)
add_dependencies(test_daemon milltwind milltwin)
milltwin_test(test_daemon_faults SOURCES test_faults.cpp test_batch.cpp test_http_limits.cpp test_reload.cpp test_rtu.cpp LIBS milltwin::daemon SQLite::SQLite3 nlohmann_json::nlohmann_json)
add_dependencies(test_daemon_faults milltwind milltwin)
# The dashboard: rollup, /api/series, the page in headless Chromium, the Grafana queries.
milltwin_test(test_dashboard SOURCES test_dashboard.cpp LIBS Boost::headers SQLite::SQLite3 nlohmann_json::nlohmann_json)
add_dependencies(test_dashboard milltwind milltwin)
# The dynamic twin ([twin.track]): a replayed batch the twin made, fitted burst by burst.
milltwin_test(test_twin_track SOURCES test_twin_track.cpp LIBS milltwin::twin Boost::headers SQLite::SQLite3 nlohmann_json::nlohmann_json)
add_dependencies(test_twin_track milltwind milltwin)
