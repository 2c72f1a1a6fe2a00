milltwin_test(test_dem
  SOURCES test_contact_model.cpp test_geometry.cpp test_settings.cpp test_accounting.cpp test_verification.cpp test_kinematics.cpp test_event_log.cpp test_snapshot.cpp test_rolling_model.cpp test_normal_model.cpp test_golden.cpp test_hopper_engine.cpp test_ball_state_file.cpp
  LIBS milltwin::dem)
