# For repositories hosted on GitHub: the README's install and test commands on Linux
# with Mesa (llvmpipe over EGL), the wheel built, checked and installed alone, and on a
# tag v<version> the upload to the package index through trusted publishing
# (docs/releasing.md).  The same checks run locally through .ci/run.
name: CI

on:
  push:
    branches: [main]
    tags: ["v*"]
  pull_request:
  workflow_dispatch:

permissions:
  contents: read

concurrency:
  group: ci-${{ github.ref }}
  cancel-in-progress: true

jobs:
  test:
    name: test (Python ${{ matrix.python-version }}, Linux, Mesa)
    runs-on: ubuntu-24.04
    strategy:
      fail-fast: false
      matrix:
        python-version: ["3.10", "3.11", "3.12", "3.13"]
    steps:
      - uses: actions/checkout@v5
      - uses: actions/setup-python@v6
        with:
          python-version: ${{ matrix.python-version }}
      - name: Mesa's EGL and drivers
        run: |
          sudo apt-get update -qq
          sudo apt-get install -y -qq --no-install-recommends libegl1 libegl-mesa0 libgl1-mesa-dri libgles2
      - name: The README's install and test commands
        run: pip install '.[test]' && pytest -q -p no:cacheprovider
      - name: ruff
        run: ruff check .

  wheel:
    name: wheel and sdist
    runs-on: ubuntu-24.04
    steps:
      - uses: actions/checkout@v5
      - uses: actions/setup-python@v6
        with:
          python-version: "3.12"
      - name: Mesa's EGL and drivers
        run: |
          sudo apt-get update -qq
          sudo apt-get install -y -qq --no-install-recommends libegl1 libegl-mesa0 libgl1-mesa-dri libgles2
      - name: A tag names the version the package says
        if: startsWith(github.ref, 'refs/tags/v')
        run: |
          version=$(python -c "import re; print(re.search(r'__version__ = \"(.+)\"', open('nprcli/_version.py').read())[1])")
          test "v$version" = "$GITHUB_REF_NAME" || { echo "tag $GITHUB_REF_NAME but nprcli/_version.py says $version"; exit 1; }
          grep -q "^## \[$version\]" CHANGELOG.md || { echo "CHANGELOG.md has no section for $version"; exit 1; }
      - name: Build the sdist, and the wheel from it
        run: |
          python -m pip install --upgrade build twine
          python -m build
      - name: twine check
        run: python -m twine check --strict dist/*
      - name: The wheel alone in a fresh environment renders every style and preset
        run: python tests/wheel_smoke.py dist/*.whl
      - name: pipx install of the wheel gives a working npr
        run: |
          pipx install dist/*.whl
          cd "$RUNNER_TEMP"
          npr --version
          npr styles
          npr render --style toon -o pipx-toon.png
      - uses: actions/upload-artifact@v6
        with:
          name: dist
          path: dist/
          if-no-files-found: error

  other-systems:
    # No EGL here: auto takes CGL (macOS) or WGL (Windows).  A hosted runner may have
    # no OpenGL 3.3 at all (Windows' basic display adapter), so this job informs and
    # does not block.
    name: wheel on ${{ matrix.os }}
    needs: wheel
    runs-on: ${{ matrix.os }}
    continue-on-error: true
    strategy:
      fail-fast: false
      matrix:
        os: [macos-14, windows-2022]
    steps:
      - uses: actions/setup-python@v6
        with:
          python-version: "3.12"
      - uses: actions/download-artifact@v7
        with:
          name: dist
          path: dist
      - name: Install the wheel, then doctor and a render
        shell: bash
        run: |
          python -m pip install dist/*.whl
          cd "$RUNNER_TEMP"
          npr --version
          npr doctor
          npr render --style toon -o toon.png

  publish:
    name: upload to the package index
    if: startsWith(github.ref, 'refs/tags/v')
    needs: [test, wheel]
    runs-on: ubuntu-24.04
    environment:
      name: pypi
      url: https://pypi.org/project/npr-render/
    permissions:
      id-token: write
    steps:
      - uses: actions/download-artifact@v7
        with:
          name: dist
          path: dist
      - uses: pypa/gh-action-pypi-publish@release/v1
