# Engines (gRPC-free, SQLite-free): each reads the map through common/map's ReferenceStore.
add_subdirectory(core)
add_subdirectory(localization)
add_subdirectory(fusion)
