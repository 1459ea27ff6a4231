"""The test suite as a package: pytest puts the checkout's root on sys.path (not tests/), so ``service``
is the repository's package and ``tests.service`` the service tests; helpers are ``tests.redis_server`` etc."""
