#include "engine/nn/clip_model.hpp"
