import pytest

import ffn


@pytest.fixture(scope="session")
def mk3s() -> ffn.Robot:
    return ffn.load_robot("mk3s")


@pytest.fixture(scope="session")
def kr6() -> ffn.Robot:
    return ffn.load_robot("kr6r900")
