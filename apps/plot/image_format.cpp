// Image formats by name and by file extension (image_format.hpp).
#include "plot/image_format.hpp"

#include <cctype>
#include <filesystem>

#include "dwplan/error.hpp"

namespace dwplan::plot {

ImageFormat parse_image_format(const std::string& name) {
  if (name == "png") return ImageFormat::png;
  if (name == "svg") return ImageFormat::svg;
  if (name == "pdf") return ImageFormat::pdf;
  DWPLAN_REQUIRE(false, "image format '" << name << "' is not one of png, svg, pdf");
  return ImageFormat::png;
}

ImageFormat image_format_of(const std::string& file_name) {
  std::string ext = std::filesystem::path(file_name).extension().string();
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  DWPLAN_REQUIRE(ext == ".png" || ext == ".svg" || ext == ".pdf",
                 "figure file '" << file_name << "': extension must be .png, .svg or .pdf");
  return parse_image_format(ext.substr(1));
}

const char* extension(ImageFormat format) {
  switch (format) {
    case ImageFormat::png:
      return "png";
    case ImageFormat::svg:
      return "svg";
    case ImageFormat::pdf:
      return "pdf";
  }
  return "png";
}

}  // namespace dwplan::plot
