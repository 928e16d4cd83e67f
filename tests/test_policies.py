"""Where ``usv-envs evaluate --policy`` finds a learned policy's files."""

import pytest

pytest.importorskip("yaml", reason='needs the train extra: pip install -e ".[train]"')

from training.policies import policy_files


def _touch(path):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("")
    return path


def test_sb3_run_and_checkpoint(tmp_path):
    run = tmp_path / "run"
    config = _touch(run / "config.yaml")
    model = _touch(run / "model.zip")
    stats = _touch(run / "vecnormalize.pkl")
    checkpoint = _touch(run / "checkpoints" / "model_250000_steps.zip")
    checkpoint_stats = _touch(run / "checkpoints" / "model_vecnormalize_250000_steps.pkl")
    for spec in (run, model):
        files = policy_files(str(spec))
        assert (files.name, files.config, files.model, files.stats) == ("run", config, model, stats)
    files = policy_files(str(checkpoint))
    assert files.config == config and files.stats == checkpoint_stats
    assert files.name == "run/checkpoints/model_250000_steps"


def test_rllib_run_and_checkpoint(tmp_path):
    run = tmp_path / "run"
    config = _touch(run / "config.yaml")
    policy = _touch(run / "policy.pt")
    checkpoint = _touch(run / "checkpoints" / "iter_3" / "policy.pt")
    files = policy_files(str(run))
    assert (files.config, files.model, files.stats) == (config, policy, None)
    files = policy_files(str(checkpoint.parent))
    assert files.config == config and files.model == checkpoint
    assert files.name == "run/checkpoints/iter_3/policy"


def test_missing_files_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"no model\.zip or policy\.pt"):
        policy_files(str(tmp_path))
    _touch(tmp_path / "lone" / "model.zip")
    with pytest.raises(FileNotFoundError, match=r"no config\.yaml"):
        policy_files(str(tmp_path / "lone"))
    with pytest.raises(FileNotFoundError, match="no pretrained model 'nope'"):
        policy_files("pretrained:nope")
