# Build the book with the README's commands (default `tutorial` budget), check it in a
# browser, and publish it on GitHub Pages, with book.zip (the HTML for offline reading)
# beside it. tests/test_ci_contract.py checks that the `run:` lines below are the README's
# commands, word for word.
name: book

on:
  push:
    branches: [main]
  pull_request:
  workflow_dispatch:

permissions:
  contents: read
  pages: write
  id-token: write

# one deployment at a time; a running deployment is allowed to finish
concurrency:
  group: pages
  cancel-in-progress: false

jobs:
  build:
    runs-on: ubuntu-24.04
    timeout-minutes: 60
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - uses: actions/setup-node@v4
        with:
          node-version: "20"
      - name: Install and build the book (the README's first command)
        run: bash scripts/install.sh && .venv/bin/python scripts/build_book.py
      - name: Check the built book in a browser
        run: KGRL_BOOK_PREBUILT=1 .venv/bin/python -m pytest tests/test_book.py -q
      - name: Stage the site (the test command below rebuilds build/book at the smoke budget)
        run: cp -r build/book/html _site && cp build/book/book.zip _site/book.zip
      - name: Run the tests (the README's test command)
        run: .venv/bin/python -m pytest tests chapters proofs --nbmake --overwrite -n 2 --dist loadgroup
      - uses: actions/upload-artifact@v4
        with:
          name: book-zip
          path: _site/book.zip
      - uses: actions/upload-pages-artifact@v3
        with:
          path: _site

  deploy:
    if: github.event_name != 'pull_request'
    needs: build
    runs-on: ubuntu-24.04
    environment:
      name: github-pages
      url: ${{ steps.deployment.outputs.page_url }}
    steps:
      - id: deployment
        uses: actions/deploy-pages@v4
