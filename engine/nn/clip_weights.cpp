#include "engine/nn/clip_weights.hpp"
