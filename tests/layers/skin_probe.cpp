// Links treekit::skin alone: the layers test reads which shared libraries it needs.
#include "treekit/skin/skin_io.h"

int main() { return treekit::encode_skin(treekit::SkinBinding{}).empty() ? 1 : 0; }
