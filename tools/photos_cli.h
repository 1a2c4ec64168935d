// geoloc-photos: real-photo tools (issue 9). Subcommands:
//   orthorectify IMAGE --cameras INT --poses EXT --dem DEM --out ORTHO.tif [--crs C] [--gsd M]
//       [--pose-crs C] [--vertical ellipsoidal|egm96] [--map MAP [--import-dem]]
//   localize --map MAP --photos DIR_OR_FILE... [--cameras INT --poses EXT] --out DIR ...
//   import DIR_OF_JPEGS --out FLIGHT_DIR [--camera camera.yaml] ...
// Messages go to stderr; exit 0 on success, 1 on a failed run, 2 on bad usage.
#pragma once

namespace geoloc {

int PhotosMain(int argc, char** argv);

}  // namespace geoloc
