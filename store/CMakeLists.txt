# store: the calibration store (SQLite through libsqlite3, PostgreSQL through
# libpq), one schema for both. Each library is loaded when a store of its kind
# is opened (libsqlite.hpp, libpq.hpp say why): their headers are used here,
# their libraries are not linked.
add_library(calbench_store database.hpp sqlite_database.cpp libsqlite.cpp postgres_database.cpp libpq.cpp store.cpp)
calbench_target_defaults(calbench_store)
target_include_directories(calbench_store SYSTEM PRIVATE ${LIBPQ_INCLUDE_DIRS} ${SQLITE3_INCLUDE_DIRS})
target_link_libraries(calbench_store PUBLIC calbench_core)
