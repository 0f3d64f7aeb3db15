#include "engine/nn/safetensors.hpp"
