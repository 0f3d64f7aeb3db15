#include <gtest/gtest.h>

#include "engine/nn/image_preprocess.hpp"
