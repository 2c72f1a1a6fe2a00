// milltwin::dem — the whole public API of the discrete element engine.
#pragma once

#include "milltwin/dem/accounting.hpp"
#include "milltwin/dem/contact_model.hpp"
#include "milltwin/dem/geometry.hpp"
#include "milltwin/dem/material.hpp"
#include "milltwin/dem/output.hpp"
#include "milltwin/dem/result.hpp"
#include "milltwin/dem/scenes.hpp"
#include "milltwin/dem/simulation.hpp"
#include "milltwin/dem/vec3.hpp"
#include "milltwin/dem/verification.hpp"
