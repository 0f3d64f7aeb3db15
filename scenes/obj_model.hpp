// Wavefront OBJ + MTL models read from a catalog zip, fitted to their catalog item's box.
#pragma once

#include <string>

#include "scenes/catalog.hpp"
#include "scenes/zip_archive.hpp"

namespace cow {

// Parses `item.model` from `zip` with its materials and textures (paths relative to the OBJ's
// folder), applies modelRotation and fits the model to the item (see Model). Throws cow::Error
// naming the item when the OBJ is missing or has no triangles; missing textures only warn.
Model loadObjModel(const ZipArchive& zip, const CatalogItem& item);

// Decodes a JPEG/PNG/BMP into RGB8, downscaled (area filter, aspect kept) to at most 512 on
// its longer side; an empty texture (width 0) when the bytes are not an image.
Texture decodeTexture(const std::string& name, const std::string& bytes);

// Rotates by item.model_rotation, then scales and moves the rotated box to width x height x
// depth (metres), centred on X and Z, bottom at y = 0.
void fitModel(Model& model, const CatalogItem& item);

}  // namespace cow
