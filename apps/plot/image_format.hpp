#pragma once
// The file formats a figure is written in (PNG, SVG, PDF) and their names and extensions.
#include <string>

namespace dwplan::plot {

enum class ImageFormat { png, svg, pdf };
/// "png", "svg", "pdf" (lower case) → format; InputError naming the value otherwise.
ImageFormat parse_image_format(const std::string& name);
/// The format of a file name by its extension (.png, .svg, .pdf, case-insensitive); InputError
/// naming the file otherwise.
ImageFormat image_format_of(const std::string& file_name);
const char* extension(ImageFormat format);  ///< "png", "svg" or "pdf"

}  // namespace dwplan::plot
