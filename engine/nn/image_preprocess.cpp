#include "engine/nn/image_preprocess.hpp"
