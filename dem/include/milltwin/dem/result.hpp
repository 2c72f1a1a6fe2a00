// milltwin::dem's results are the project's one Result (milltwin/base/result.hpp).
#pragma once

#include "milltwin/base/result.hpp"

namespace milltwin::dem {

using milltwin::Error;
using milltwin::Ok;
using milltwin::Result;
using milltwin::Status;

}  // namespace milltwin::dem
