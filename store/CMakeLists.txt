# store: the calibration store (SQLite through libsqlite3, PostgreSQL through
# libpq), one schema for both. libpq is loaded when a PostgreSQL store is
# opened (libpq.hpp says why): its header is used here, its library is not linked.
add_library(calbench_store database.hpp sqlite_database.cpp postgres_database.cpp libpq.cpp store.cpp)
calbench_target_defaults(calbench_store)
target_include_directories(calbench_store SYSTEM PRIVATE ${LIBPQ_INCLUDE_DIRS})
target_link_libraries(calbench_store PUBLIC calbench_core PRIVATE PkgConfig::SQLITE3 ${CMAKE_DL_LIBS})
