"""The environment an engine process starts in."""

from dem_orch.engines.profiles import SESSION_DIR_ENV, SINGLETON_ENV, engine_environment


def test_one_rank_skips_the_transports_it_never_uses(monkeypatch):
    for name in SINGLETON_ENV:
        monkeypatch.delenv(name, raising=False)
    env = engine_environment(1)
    assert {k: env[k] for k in SINGLETON_ENV} == SINGLETON_ENV


def test_ranks_under_a_launcher_keep_open_mpi_defaults(monkeypatch):
    # Two ranks talk through shared memory: "btl self" alone would stop them.
    for name in SINGLETON_ENV:
        monkeypatch.delenv(name, raising=False)
    assert not set(SINGLETON_ENV) & set(engine_environment(2))


def test_the_users_own_settings_win(monkeypatch):
    monkeypatch.setenv("OMPI_MCA_btl", "self,vader,tcp")
    monkeypatch.setenv("DEM_ORCH_UNRELATED", "kept")
    env = engine_environment(1)
    assert env["OMPI_MCA_btl"] == "self,vader,tcp"
    assert env["DEM_ORCH_UNRELATED"] == "kept"


def test_each_engine_keeps_its_session_files_in_a_tree_of_its_own(monkeypatch, tmp_path):
    monkeypatch.delenv(SESSION_DIR_ENV, raising=False)
    assert engine_environment(1, str(tmp_path))[SESSION_DIR_ENV] == str(tmp_path)
    assert engine_environment(2, str(tmp_path))[SESSION_DIR_ENV] == str(tmp_path)
    assert SESSION_DIR_ENV not in engine_environment(1)
    monkeypatch.setenv(SESSION_DIR_ENV, "/elsewhere")
    assert engine_environment(1, str(tmp_path))[SESSION_DIR_ENV] == "/elsewhere"
