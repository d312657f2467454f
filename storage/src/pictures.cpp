// Movements' pictures (PNG or JPEG), per protocol version.
#include <handlab/storage/study.h>

#include <span>

#include "rows.h"

namespace handlab::storage {

using namespace detail;

void put_picture(Database& db, Id protocol, const std::string& movement, const Picture& p) {
  db.statement(
        "INSERT INTO movement_pictures (protocol_id, movement, media_type, data, created_at) "
        "VALUES (?1, ?2, ?3, ?4, ?5) ON CONFLICT (protocol_id, movement) DO UPDATE SET "
        "media_type = excluded.media_type, data = excluded.data, created_at = excluded.created_at")
      .bind(1, protocol)
      .bind(2, movement)
      .bind(3, p.media_type)
      .bind_blob(4, std::as_bytes(std::span(p.data)))
      .bind(5, now_utc())
      .run();
}

std::optional<Picture> find_picture(Database& db, Id protocol, const std::string& movement) {
  auto& s = db.statement(
      "SELECT media_type, data, created_at FROM movement_pictures "
      "WHERE protocol_id = ?1 AND movement = ?2");
  return one<Picture>(s.bind(1, protocol).bind(2, movement), [](const Statement& r) {
    const auto bytes = r.blob(1);
    return Picture{r.text(0),
                   std::string(reinterpret_cast<const char*>(bytes.data()), bytes.size()),
                   r.text(2)};
  });
}

std::vector<std::string> picture_movements(Database& db, Id protocol) {
  auto& s = db.statement(
      "SELECT movement FROM movement_pictures WHERE protocol_id = ?1 ORDER BY movement");
  return all<std::string>(s.bind(1, protocol), [](const Statement& r) { return r.text(0); });
}

bool delete_picture(Database& db, Id protocol, const std::string& movement) {
  db.statement("DELETE FROM movement_pictures WHERE protocol_id = ?1 AND movement = ?2")
      .bind(1, protocol)
      .bind(2, movement)
      .run();
  return changed(db);
}

void copy_pictures(Database& db, Id from, Id to, const std::vector<std::string>& movements) {
  for (const std::string& m : movements)
    db.statement(
          "INSERT INTO movement_pictures (protocol_id, movement, media_type, data, created_at) "
          "SELECT ?2, movement, media_type, data, created_at FROM movement_pictures "
          "WHERE protocol_id = ?1 AND movement = ?3")
        .bind(1, from)
        .bind(2, to)
        .bind(3, m)
        .run();
}

}  // namespace handlab::storage
