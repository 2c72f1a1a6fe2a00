# deploy/: the Prometheus rules and scrape config against Debian's promtool and
# prometheus (package prometheus; scripts/deps.sh). Exit 77 = skipped when not installed.
find_program(MILLTWIN_PROMTOOL promtool)
set(_prom_dir ${PROJECT_SOURCE_DIR}/deploy/prometheus)
if(MILLTWIN_PROMTOOL)
  add_test(NAME deploy_promtool_check_rules COMMAND ${MILLTWIN_PROMTOOL} check rules ${_prom_dir}/milltwin.rules.yml)
  add_test(NAME deploy_promtool_check_config COMMAND ${MILLTWIN_PROMTOOL} check config ${_prom_dir}/prometheus.yml)
  add_test(NAME deploy_promtool_test_rules COMMAND ${MILLTWIN_PROMTOOL} test rules milltwin.rules.test.yml
           WORKING_DIRECTORY ${_prom_dir})
  # The Grafana dashboard's PromQL parses and filters by its `mill` variable.
  add_test(NAME deploy_grafana_promql
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/grafana_promql.py
                   ${PROJECT_SOURCE_DIR}/deploy/grafana/dashboards/milltwin.json ${MILLTWIN_PROMTOOL})
else()
  message(STATUS "promtool not found: deploy_promtool_* tests not registered (scripts/deps.sh installs prometheus)")
endif()
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME deploy_prometheus_scrape
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/prometheus_scrape.py
                   ${PROJECT_BINARY_DIR}/bin ${PROJECT_SOURCE_DIR})
  set_tests_properties(deploy_prometheus_scrape PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 180)
endif()

# The Debian package: debian/ with debhelper (scripts/deb.sh on the built binaries), lintian
# errors = 0, dpkg -c, dpkg-deb -x into a scratch root, the units verified, purge leaves no link.
add_test(NAME deploy_deb_package
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/deb_package.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} ${PROJECT_VERSION})
set_tests_properties(deploy_deb_package PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 RUN_SERIAL ON)
