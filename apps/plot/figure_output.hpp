#pragma once
// Rendering a Figure (figure.hpp) with Cairo and writing it: PNG through an image surface, SVG
// and PDF through vector surfaces, chosen by the file extension, and written atomically
// (dwplan/io/atomic_output.hpp): a failed render or write throws and leaves no file under the
// final name.
#include <string>
#include <vector>

#include "dwplan/io/atomic_output.hpp"
#include "plot/figure.hpp"

namespace dwplan::plot {

/// Renders `figure` to `directory/name` (format from the extension) atomically. Throws
/// InputError for an invalid figure (no panel, a size out of range, mismatched layer sizes,
/// non-finite coordinates) or an unknown extension, and InputError/std::runtime_error when
/// Cairo or the file system fails; the final name then does not exist (or keeps its old
/// content) and no temporary is left.
void save_figure(const Figure& figure, const OutputDirectory& directory, const std::string& name);
/// The same for a path "DIR/NAME.ext" (DIR is created if missing; "NAME.ext" alone = ".").
void save_figure(const Figure& figure, const std::string& path);

/// Renders to an in-memory ARGB32 image (the PNG path without the file), row-major, 4 bytes per
/// pixel in Cairo's native order; for tests and previews.
std::vector<unsigned char> render_pixels(const Figure& figure, int& stride);

}  // namespace dwplan::plot
