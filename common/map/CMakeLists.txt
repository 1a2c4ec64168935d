# The engines' read-only view of the map store (db/ implements it).
geoloc_add_library(NAME map INTERFACE HDRS reference_store.h PUBLIC_LINK_LIBS absl::status absl::statusor)
