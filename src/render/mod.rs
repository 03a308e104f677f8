//! A small software rasteriser that draws face meshes to PNG with simple shading.
