#include <gtest/gtest.h>

#include "engine/nn/safetensors.hpp"
