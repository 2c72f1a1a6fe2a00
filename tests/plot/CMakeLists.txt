milltwin_test(test_plot SOURCES test_plot.cpp LIBS milltwin::plot)

# The pictures users get, rendered (rsvg-convert) and their ticks checked (check_svg.py);
# the ParaView files parsed back (check_vtk.py). pictures.sh runs the commands that write them.
find_program(RSVG_CONVERT rsvg-convert)
find_package(Python3 COMPONENTS Interpreter)
if(RSVG_CONVERT AND Python3_FOUND)
  add_test(NAME plot_pictures
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/pictures.sh $<TARGET_FILE:milltwin> ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/pictures ${Python3_EXECUTABLE})
  set_tests_properties(plot_pictures PROPERTIES TIMEOUT 300)
else()
  message(WARNING "rsvg-convert or python3 missing (scripts/deps.sh): the plot_pictures test is not registered")
endif()
