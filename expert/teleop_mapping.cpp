#include "expert/teleop_mapping.hpp"
