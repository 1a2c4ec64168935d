#include "tools/photos_cli.h"

int main(int argc, char** argv) { return geoloc::PhotosMain(argc, argv); }
