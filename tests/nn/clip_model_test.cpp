#include <gtest/gtest.h>

#include "engine/nn/clip_model.hpp"
