// Links treekit::render alone: the layers test reads which shared libraries it needs.
#include "treekit/render/image.h"

int main() { return treekit::encode_png(treekit::make_image(2, 2)).empty() ? 1 : 0; }
