"""interseg_cli.io"""
