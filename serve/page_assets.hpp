#pragma once
// The station page, its script and its style (serve/web/), compiled in: the
// page needs nothing but this binary, and the CSP allows nothing else.
#include <string>

namespace calbench::serve {

// The page, with the token its POSTs carry in a meta element.
std::string station_page(const std::string& token);
const std::string& station_script();
const std::string& station_style();

}  // namespace calbench::serve
