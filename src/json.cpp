#include <sd/core/error.h>
#include <sd/core/json.h>

#include <set>
#include <vector>

namespace sd {
using nlohmann::json;

namespace {
// Where the parser is: one frame per open object or array, with the object's keys so far and the
// current key, or the array's current index.
struct Frame {
  bool object = false;
  std::set<std::string> keys;
  std::string key;
  long index = -1;
};

std::string where(const std::vector<Frame>& stack, std::size_t upto) {
  std::string path;
  for (std::size_t k = 0; k < upto; ++k)
    path += "/" + (stack[k].object ? stack[k].key : std::to_string(stack[k].index));
  return path.empty() ? "/" : path;
}
}  // namespace

json parse_json(const std::string& text) {
  std::vector<Frame> stack;
  const json::parser_callback_t check = [&stack](int, json::parse_event_t event, json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
      case json::parse_event_t::array_start:
        if (!stack.empty() && !stack.back().object) ++stack.back().index;
        stack.push_back({event == json::parse_event_t::object_start, {}, {}, -1});
        break;
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        if (!stack.empty()) stack.pop_back();
        break;
      case json::parse_event_t::key:
        if (!stack.empty() && parsed.is_string()) {
          Frame& top = stack.back();
          top.key = parsed.get<std::string>();
          if (!top.keys.insert(top.key).second) {
            std::string key = top.key;
            if (key.size() > 200) key = key.substr(0, 200) + "…";
            throw InvalidInput("duplicate key '" + key + "' in the object at " + where(stack, stack.size() - 1));
          }
        }
        break;
      case json::parse_event_t::value:
        if (!stack.empty() && !stack.back().object) ++stack.back().index;
        break;
    }
    return true;
  };
  return json::parse(text, check);
}

json read_json_file(const std::filesystem::path& path, std::uintmax_t max_bytes) {
  const std::string text = read_text_file(path, max_bytes);
  try {
    return parse_json(text);
  } catch (const json::exception& e) {
    throw InvalidInput(path.string() + ": invalid JSON: " + json_message(e));
  } catch (const InvalidInput& e) {
    throw InvalidInput(path.string() + ": " + e.what());
  }
}

}  // namespace sd
