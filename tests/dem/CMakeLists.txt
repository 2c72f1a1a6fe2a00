milltwin_test(test_dem
  SOURCES test_contact_model.cpp test_geometry.cpp test_settings.cpp test_accounting.cpp test_verification.cpp test_kinematics.cpp test_event_log.cpp test_snapshot.cpp test_rolling_model.cpp test_normal_model.cpp test_golden.cpp test_hopper_engine.cpp test_ball_state_file.cpp test_timed_cut.cpp test_way_choice.cpp
  LIBS milltwin::dem)
# the engine's private parts that are unit-tested alone (timed_cut.hpp, way_choice.hpp)
target_include_directories(test_dem PRIVATE ${PROJECT_SOURCE_DIR}/dem/src)
