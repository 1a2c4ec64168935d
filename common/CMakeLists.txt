# Foundations, no gRPC and no engine: util, geodesy and rasters' georeference, rigid
# transforms, images and features, the engines' read-only map interface. Dependency order.
add_subdirectory(util)
add_subdirectory(geo)
add_subdirectory(geometry)
add_subdirectory(image)
add_subdirectory(map)
