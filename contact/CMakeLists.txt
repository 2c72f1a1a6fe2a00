# milltwin::contact — the contact sub-model keys of every file that sets contacts (mill
# files, hopper files): one reader of contact.<pair>.rolling_model, normal_model, cohesion
# and their coefficients into dem::InteractionSettings.
add_library(milltwin_contact src/contact_keys.cpp)
add_library(milltwin::contact ALIAS milltwin_contact)
target_include_directories(milltwin_contact PUBLIC include)
target_link_libraries(milltwin_contact PUBLIC milltwin::dem milltwin::config nlohmann_json::nlohmann_json)
